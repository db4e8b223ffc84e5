"""Deployment: the value network outside PyTorch (ONNX, onnxruntime)."""
