"""world_service."""
