"""Files of a run: the trace as Parquet (:mod:`.trace`) and the figures as PNG (:mod:`.figures`)."""
