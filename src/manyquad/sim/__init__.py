"""Physics setup: Newton models per topology group, stepping, the control layer on Newton state."""
