"""Live prediction on a surveillance feed: feed readers, 1 Hz tracks, the predictor loop, alerts, evaluation."""
