# The trainer on the host's NVIDIA GPUs (the NVIDIA Container Toolkit installed), from the
# CUDA image: docker compose -f docker-compose.yml -f docker-compose.gpu.yml up --build
services:
  trainer:
    build:
      context: .
      args:
        BASE_IMAGE: pytorch/pytorch:2.5.1-cuda12.4-cudnn9-runtime
        VENV_FLAGS: --system-site-packages
    image: smil-studio:cuda
    deploy:
      resources:
        reservations:
          devices:
            - driver: nvidia
              count: all
              capabilities: [gpu]
