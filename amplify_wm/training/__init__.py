"""One generic trainer (accelerate) and model checkpoints (config.json + safetensors)."""
