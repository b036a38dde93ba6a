"""Plants, tracking controllers, event triggers, coordination and simulation."""
