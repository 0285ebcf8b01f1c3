"""Pictures of a run without a viewer: its time series from a bag and the standard PNG figures."""
