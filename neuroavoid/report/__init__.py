"""Stage 5: what a run leaves behind (output folders with one atomic writer, figures, video,
the HTML report, MuJoCo's viewer).  Uses the stages below it."""
