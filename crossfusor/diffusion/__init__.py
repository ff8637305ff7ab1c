"""The Crossfusor diffusion forecaster: its config, noise schedule and samplers, the encoders
and U-Net, the network and its losses, the `Crossfusor` predictor, spread calibration,
ensembles and `runtime` (the network on ONNX Runtime, for inference)."""
