"""Frozen text and image encoders (DESIGN.md §6): ONNX export (export.py, torch) and the run-time classes
(text.TextEncoder, image.ImageEncoder: numpy + onnxruntime + tokenizers/Pillow, no torch)."""
