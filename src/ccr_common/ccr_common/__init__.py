"""What every CCR node shares: topic names, QoS, parameter schemas and the node runner."""
