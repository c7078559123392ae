"""Retargeting of NTU-25 joint positions onto arbitrary armatures (numpy only, no bpy)."""
