# SMIL Studio's image: the robot side (`smil serve`) and the trainer (`smil worker`) alike.
#
#   docker build -t smil-studio .                        # CPU (the default)
#   docker build -t smil-studio:cuda \
#     --build-arg BASE_IMAGE=pytorch/pytorch:2.5.1-cuda12.4-cudnn9-runtime .  # a CUDA base image
#
# The package is installed exactly as `make run` installs it (`make install`: a virtual
# environment in .venv, `pip install -e '.[dev]'`). On a CUDA base image the environment
# sees the image's own PyTorch (VENV_FLAGS), so pip keeps it instead of fetching another.
ARG BASE_IMAGE=python:3.11-slim-bookworm
FROM ${BASE_IMAGE}

# CPU wheels of PyTorch unless the base image brought its own (a few hundred MB, not GBs)
ARG TORCH_INDEX=https://download.pytorch.org/whl/cpu
ARG VENV_FLAGS=
ENV PIP_EXTRA_INDEX_URL=${TORCH_INDEX} \
    PIP_NO_CACHE_DIR=1 \
    PYTHONUNBUFFERED=1 \
    PYTHON=python3

RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends make \
 && rm -rf /var/lib/apt/lists/*

WORKDIR /app
COPY . /app
RUN make install VENV_FLAGS="${VENV_FLAGS}"
ENV PATH=/app/.venv/bin:$PATH

# the page (smil serve --port); the data folder is a volume (docker-compose.yml)
EXPOSE 8000
VOLUME ["/data"]
CMD ["smil", "serve", "--robot", "sim", "--host", "0.0.0.0", "--port", "8000", "--data", "/data"]
