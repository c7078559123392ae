"""Every difference between Blender versions (4.2 … 5.3) lives in this package, one module per area."""
