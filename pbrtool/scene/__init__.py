"""Look-dev scenes: schema, planning only what a scene needs, baking with a manifest."""
