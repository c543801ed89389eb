"""Where tasks run: one executor protocol, its in-process implementation (Dask's is :mod:`dexmanip.distributed`)."""
