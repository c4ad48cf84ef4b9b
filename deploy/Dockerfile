# One image for every teleassist service (and the CLI tools): `teleassist run SERVICE`.
#
#   docker build -f deploy/Dockerfile -t teleassist .        (from the repository root)
#
# Two stages: the build stage makes a virtual environment with teleassist and
# its dependencies from wheels; the runtime stage copies only that venv onto a
# fresh slim Python, so no compiler, pip cache or source tree ships. The
# services run as an unprivileged user; the lake is a volume it owns.
ARG PYTHON_VERSION=3.11

FROM python:${PYTHON_VERSION}-slim AS build
ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
RUN python -m venv /opt/teleassist \
 && /opt/teleassist/bin/pip install "pip>=23.1" "setuptools>=68" wheel
WORKDIR /src
# the distribution's folders, as pyproject.toml's package-dir names them
COPY pyproject.toml README.md ./
COPY src ./src
COPY schemas ./schemas
COPY services ./services
COPY plugins ./plugins
COPY analysis ./analysis
RUN /opt/teleassist/bin/pip install . \
 && /opt/teleassist/bin/teleassist --version

FROM python:${PYTHON_VERSION}-slim AS runtime
LABEL org.opencontainers.image.title="teleassist" \
      org.opencontainers.image.description="Interface-aware assistance for assistive-robot teleoperation: every service of the pipeline" \
      org.opencontainers.image.licenses="Apache-2.0"
ENV PATH=/opt/teleassist/bin:$PATH \
    PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    TELEASSIST_LAKE=/data/lake \
    TELEASSIST_MODEL_STORE=/data/models
# uid/gid 10001: no clash with host users. The data folders exist in the image, so
# the named volumes that compose mounts there are created owned by this user.
RUN groupadd --system --gid 10001 teleassist \
 && useradd --system --uid 10001 --gid teleassist --home-dir /home/teleassist --create-home --shell /usr/sbin/nologin teleassist \
 && mkdir -p /data/lake /data/models /data/study \
 && chown -R teleassist:teleassist /data
COPY --from=build /opt/teleassist /opt/teleassist
USER teleassist:teleassist
WORKDIR /home/teleassist
# /metrics of the service (bound to 0.0.0.0 only through the compose environment)
EXPOSE 9464
ENTRYPOINT ["teleassist"]
CMD ["--help"]
