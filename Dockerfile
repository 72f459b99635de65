# One image for every role of the cell: `palletizer emulator` (the default), `palletizer hmi`,
# `palletizer fault`, and the per-device services. Installs the package the normal way:
#   docker build -t palletizer .
# or, where no package index is reachable, from a wheel folder made beforehand
# (`pip wheel -w build/wheels .`) inside the build context:
#   docker build --build-arg PIP_NO_INDEX=1 --build-arg PIP_FIND_LINKS=/src/build/wheels .
ARG BASE=python:3.11-slim-bookworm
FROM ${BASE}

ARG PIP_NO_INDEX=
ARG PIP_FIND_LINKS=
COPY . /src
# A venv: Debian's own python3 refuses system-wide pip installs (PEP 668); python:*-slim
# images are fine with either. The PIP_* build args pass straight to pip when set; with
# PIP_NO_INDEX the package itself comes from the wheel folder too (no build step offline).
# One RUN, few steps: each step is a full copy of the file system on the vfs storage driver
# scripts/docker-demo uses.
RUN set -eu; \
    [ -n "$PIP_NO_INDEX" ] || unset PIP_NO_INDEX; \
    [ -n "$PIP_FIND_LINKS" ] || unset PIP_FIND_LINKS; \
    python3 -m venv /opt/palletizer; \
    pkg=/src; [ -z "${PIP_NO_INDEX:-}" ] || pkg=palletizer; \
    /opt/palletizer/bin/pip install --no-cache-dir --disable-pip-version-check "$pkg"; \
    rm -rf /src; \
    useradd --system --uid 10001 --home-dir /nonexistent --shell /usr/sbin/nologin palletizer
ENV PATH=/opt/palletizer/bin:$PATH PYTHONUNBUFFERED=1 PALLETIZER_HEALTH_PORT=5020
USER palletizer
# Healthy = the role's TCP port accepts connections (Modbus for the cell; a service that
# listens elsewhere sets PALLETIZER_HEALTH_PORT, one that listens nowhere disables this).
HEALTHCHECK --interval=2s --timeout=3s --start-period=5s --retries=30 \
    CMD ["python3", "-c", "import os, socket; socket.create_connection(('127.0.0.1', int(os.environ['PALLETIZER_HEALTH_PORT'])), 2).close()"]
ENTRYPOINT ["palletizer"]
CMD ["emulator", "--host", "0.0.0.0", "--port", "5020"]
