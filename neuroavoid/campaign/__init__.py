"""Stage 6: campaigns of random cases (the case generator and its verdicts, the engine, the
database, the report).  Uses the stages below it."""
