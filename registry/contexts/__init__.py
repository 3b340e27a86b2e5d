"""The context bank: FiLM context vectors per (model version, surface, tool), with revisions."""
