# syntax=docker/dockerfile:1
# tipforce service image: the API, the in-process job runner and `tipforce worker`, with
# ONNX Runtime and without torch (training happens elsewhere; `pip install .` installs no
# `train` extra). Build: docker build -t tipforce .   Run:
#   docker run -p 8000:8000 -p 8001:8001 -v tipforce-data:/data tipforce
# (8001 is the OIP gRPC port), then create a key:
#   docker exec <container> tipforce keys create --name ops --scope admin

ARG PYTHON=python:3.11-slim-bookworm

# --- build: install the package and its runtime dependencies into a virtualenv ---------
FROM ${PYTHON} AS build
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
# A C compiler for the compiled modules (app/streaming/_fastlane.pyx and _tick.pyx, built by
# setup.py with Cython); only this stage has it, the runtime stage copies the built virtualenv.
RUN apt-get update && apt-get install -y --no-install-recommends gcc libc6-dev \
    && rm -rf /var/lib/apt/lists/*
RUN python -m venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH
WORKDIR /src
COPY pyproject.toml setup.py README.md alembic.ini ./
COPY app ./app
COPY registry ./registry
COPY runtime ./runtime
COPY training ./training
COPY physics ./physics
COPY robotio ./robotio
COPY client ./client
COPY signals ./signals
COPY migrations ./migrations
# The same install as CI, without the train and dev extras: no torch in this image.
RUN pip install --upgrade pip && pip install . \
    && python -c "import onnxruntime, fastapi_offline, app.main, app.streaming._fastlane, app.streaming._tick" \
    && ! python -c "import torch" 2>/dev/null

# --- runtime: the virtualenv only, a non-root user, a data volume ----------------------
FROM ${PYTHON} AS runtime
RUN groupadd --system --gid 10001 tipforce \
    && useradd --system --uid 10001 --gid tipforce --home-dir /home/tipforce \
       --create-home --shell /usr/sbin/nologin tipforce \
    && mkdir -p /data && chown tipforce:tipforce /data
COPY --from=build /opt/venv /opt/venv
ENV PATH=/opt/venv/bin:$PATH \
    PYTHONUNBUFFERED=1 \
    TIPFORCE_DATA_DIR=/data \
    NUMBA_CACHE_DIR=/tmp/numba-cache
USER tipforce
WORKDIR /home/tipforce
VOLUME ["/data"]
EXPOSE 8000 8001
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; r = urllib.request.urlopen('http://127.0.0.1:8000/v2/health/ready', timeout=4); sys.exit(0 if r.status == 200 else 1)"]
CMD ["tipforce", "serve", "--host", "0.0.0.0", "--port", "8000"]
