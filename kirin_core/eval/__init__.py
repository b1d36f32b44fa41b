"""Motion evaluation (DESIGN.md §10): a small contrastive text–motion evaluator, Table-1 metrics, physical metrics
and semantic probes. ``kirin eval motion``."""
