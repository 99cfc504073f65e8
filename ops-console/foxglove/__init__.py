"""hexwire.ops.foxglove: `hexwire foxglove`, the live bridge from zenoh to Foxglove's WebSocket protocol."""
