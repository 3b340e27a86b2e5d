"""Support trials: uploaded files stored once by content digest, with their metadata."""
