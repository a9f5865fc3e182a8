# Slim run-time image for every imocap service: numpy, scipy, onnxruntime, zenoh, protobuf, pyserial; no torch.
#   docker build -f deploy/Dockerfile -t imocap .
#   docker run --rm imocap router --listen tcp/0.0.0.0:7447
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /opt/imocap
# Dependencies first (cached layer), then the code. The base install has no torch (extra 'train').
COPY pyproject.toml README.md LICENSE ./
COPY imocap ./imocap
COPY services ./services
COPY models ./models
COPY deploy/router-*.json5 ./deploy/
RUN pip install . \
 && useradd --system --uid 10001 --gid dialout --home /opt/imocap imocap \
 && mkdir -p /var/lib/imocap/fusion /var/lib/imocap/anatomy && chown -R imocap:dialout /var/lib/imocap
# Fusion checkpoints live in /var/lib/imocap/fusion (a volume in compose.yaml; the folder exists here so
# that a new volume is owned by the service user). numba's compiled-code cache cannot go beside the
# root-owned sources, so it goes to /tmp.
# services/ is found from the working directory (the service adapters live beside the package).
ENV PYTHONPATH=/opt/imocap IMOCAP_ROUTER=tcp/router:7447 NUMBA_CACHE_DIR=/tmp/numba-cache
USER imocap
ENTRYPOINT ["imocap"]
CMD ["--help"]
