"""Pictures of the results: plots, reports and the 3-D viewer."""
