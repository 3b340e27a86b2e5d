"""The server-rendered dashboard: context bank, PCA map, models, jobs, live streams."""
