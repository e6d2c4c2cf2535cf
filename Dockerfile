# One Dockerfile, one image per group of services: each image installs only its extras from
# uv.lock (build argument EXTRAS), so the camera's OpenCV is not in the arms' image and the
# simulator's MuJoCo is on no robot image. compose.yaml builds them all; docs/deploy.md says why.
#
#   docker build --network host --build-arg EXTRAS=sensor -t huggiebot-sensor .
#   docker run --rm --network host huggiebot-sensor sensor --port socket://127.0.0.1:7710
#
# BASE: any Debian-like image with Python 3.11+ as python3 (default: the official slim image;
# CI passes a locally built Debian bookworm with Debian's own Python).
ARG BASE=python:3.11-slim-bookworm

# --- build: uv makes /app/.venv from the lock file ------------------------------------------
FROM ${BASE} AS build
ENV UV_NATIVE_TLS=1 \
    UV_PYTHON_DOWNLOADS=never \
    UV_PYTHON=python3 \
    UV_LINK_MODE=copy \
    UV_COMPILE_BYTECODE=1 \
    UV_NO_CACHE=1
# uv, fetched from PyPI and checked against its pinned SHA-256 (the quickstart's own script),
# so a base needs nothing but python3; it stays in this stage.
COPY scripts/fetch_uv.py /tmp/fetch_uv.py
RUN cp "$(python3 /tmp/fetch_uv.py)" /usr/local/bin/uv && uv --version
WORKDIR /app
ARG EXTRAS=""
# Dependencies first (their layer survives source changes), then the project itself.
COPY pyproject.toml uv.lock ./
RUN uv sync --frozen --no-dev --no-install-project \
        $(for e in $(echo "$EXTRAS" | tr ',' ' '); do printf -- '--extra %s ' "$e"; done)
COPY README.md ./
COPY common common
COPY services services
COPY sim sim
RUN uv sync --frozen --no-dev \
        $(for e in $(echo "$EXTRAS" | tr ',' ' '); do printf -- '--extra %s ' "$e"; done) \
    && .venv/bin/python -m compileall -q common services sim

# --- run ------------------------------------------------------------------------------------
FROM ${BASE}
ENV PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    PATH=/app/.venv/bin:$PATH
# The services run as this user; dialout owns serial ports, plugdev and video the RealSense.
RUN useradd --uid 10001 --user-group --create-home --home-dir /home/huggiebot \
        --groups dialout,plugdev,video huggiebot \
    && mkdir -p /models /recordings /certs /ca \
    && chown huggiebot:huggiebot /models /recordings /certs /ca
# Debian packages some extras need at run time (the RealSense library needs libusb).
ARG APT_PACKAGES=""
RUN if [ -n "$APT_PACKAGES" ]; then \
        apt-get update && apt-get install -y --no-install-recommends $APT_PACKAGES \
        && rm -rf /var/lib/apt/lists/*; \
    fi
COPY --from=build /app /app
WORKDIR /app
RUN huggiebot --help > /dev/null
USER huggiebot
# Healthy = the service named by HEALTHCHECK_SERVICE holds its liveliness token and reports
# 'running' (huggiebot bus wait); compose.yaml disables the check for its one-shot jobs.
HEALTHCHECK --interval=30s --timeout=12s --start-period=60s --retries=3 \
    CMD [ -z "$HEALTHCHECK_SERVICE" ] || huggiebot bus wait "$HEALTHCHECK_SERVICE" --timeout 8 --quiet
ENTRYPOINT ["huggiebot"]
CMD ["--help"]
