"""Layer 0: facts every stage shares (constants, the error type, mosaic layouts, rig facts).

Imports nothing else from spectropol.
"""
