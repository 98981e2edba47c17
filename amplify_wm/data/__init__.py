"""Episodes on disk: HDF5 layout, readers (Meta-World, LIBERO, video folders)."""
