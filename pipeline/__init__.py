"""The shell around :mod:`stages`: workflows, clips, the zarr run store, the Dask graph, exports, the CLI."""

__version__ = "0.1.0"
