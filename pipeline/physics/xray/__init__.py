"""Biplanar x-ray: DLT camera models and reconstruction, image-intensifier undistortion, gaps."""
