"""Layer 5 of 6 — what runs leave behind: run and sweep records, report files and provenance,
stage-graph drawings, the MLflow callback."""
