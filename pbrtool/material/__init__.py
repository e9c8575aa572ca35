"""Material model: schema, loading with positions, derived shading inputs."""
