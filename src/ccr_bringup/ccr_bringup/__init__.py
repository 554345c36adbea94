"""Launch, recording, replay and analysis tools of the CCR stack."""
