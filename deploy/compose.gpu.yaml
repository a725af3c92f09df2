# GPU inference: the server runs from the `gpu` image target (onnxruntime-gpu with CUDA 12 /
# cuDNN 9 from pip) and asks ONNX Runtime for CUDA first. Needs the NVIDIA driver and the NVIDIA
# Container Toolkit on the host. Robots stay on the CPU image: MuJoCo physics needs no GPU.
#
#   docker compose -f compose.yaml -f deploy/compose.gpu.yaml up --build
services:
  server:
    image: ${DIFFUSELOCO_GPU_IMAGE:-diffuseloco:gpu}
    build:
      # Paths in an override file are relative to the first -f file (the repository root).
      context: .
      target: gpu
    gpus: all
    environment:
      DIFFUSELOCO_PROVIDERS: ${DIFFUSELOCO_GPU_PROVIDERS:-cuda,cpu}
