"""Kirin core: bpy-free quadruped body model, rigging, motion and diffusion (DESIGN.md §1).

Importing this package is cheap: it never imports bpy, and torch only inside training/export tools.
"""
__version__ = "0.1.0"
