# diffuseloco deployment image: inference server (`diffuseloco serve`) and simulated robot
# (`diffuseloco robot`). Only the `serve` extra is installed: ONNX Runtime, Zenoh, FastAPI, MuJoCo.
# No torch: training and export happen elsewhere (`pip install '.[train]'`), the image only runs
# exported .onnx checkpoints.
#
#   docker build -t diffuseloco .                          # CPU image (default target `runtime`)
#   docker build --target gpu -t diffuseloco:gpu .         # onnxruntime-gpu instead of onnxruntime
#   docker build --build-arg WITH_VIDEO=1 -t diffuseloco . # + libosmesa6 for offscreen video
#   docker build --build-arg PIP_NO_INDEX=1 -t diffuseloco . # offline: wheels from wheelhouse/
#
# No `# syntax=` line: it makes BuildKit pull its frontend image from Docker Hub, which an offline
# site (or a registry mirror without docker/dockerfile) cannot reach; the engine's built-in
# frontend reads this file.
#
# MuJoCo physics needs no GPU. OSMesa is only for rendering videos headless (MUJOCO_GL=osmesa).

ARG PYTHON_VERSION=3.11
ARG DEBIAN_RELEASE=bookworm

# ---------------------------------------------------------------------------------------------
# builder: install the project and its runtime extra into a self-contained venv.
# ---------------------------------------------------------------------------------------------
FROM python:${PYTHON_VERSION}-slim-${DEBIAN_RELEASE} AS builder

# Wheels in wheelhouse/ (empty in git) are always looked at first; PIP_NO_INDEX=1 makes them
# the only source, for a site without PyPI (`pip wheel -w wheelhouse '.[serve]' pip
# setuptools wheel` on a machine that has it; scripts/compose_smoke.sh does that).
ARG PIP_NO_INDEX=0
ENV PIP_DISABLE_PIP_VERSION_CHECK=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_FIND_LINKS=/wheels \
    PIP_NO_INDEX=${PIP_NO_INDEX} \
    PYTHONDONTWRITEBYTECODE=1 \
    VIRTUAL_ENV=/opt/venv \
    PATH=/opt/venv/bin:$PATH

COPY wheelhouse/ /wheels/
RUN python -m venv /opt/venv && pip install --upgrade pip setuptools wheel

WORKDIR /src
# Only what the wheel is built from (see .dockerignore): no tests, data, runs or checkpoints.
COPY pyproject.toml README.md ./
COPY protocol/ protocol/
COPY sim/ sim/
COPY trainer/ trainer/
COPY server/ server/
COPY robot_client/ robot_client/
COPY diffuseloco_cli/ diffuseloco_cli/
# `diffuseloco bench` runs on the robot's own computer too.
COPY bench/ bench/

# A regular (non-editable) install, so the runtime stage needs only /opt/venv, not /src.
RUN pip install '.[serve]' \
    && if pip show torch >/dev/null 2>&1; then echo 'torch must not be in the image' >&2; exit 1; fi

# ---------------------------------------------------------------------------------------------
# builder-gpu: the same venv with onnxruntime-gpu in place of onnxruntime (both ship the same
# `onnxruntime` module and must never be installed together). The `cuda,cudnn` extras pull the
# CUDA runtime, cuBLAS, cuFFT, cuRAND and cuDNN as pip wheels matching the wheel's build (CUDA 13 +
# cuDNN 9 for onnxruntime-gpu 1.32 on PyPI), so the base can stay python:slim. The host needs an
# NVIDIA driver new enough for that CUDA major (>= 580 for CUDA 13) and the NVIDIA Container
# Toolkit. Pin with e.g. --build-arg ONNXRUNTIME_GPU_SPEC='onnxruntime-gpu[cuda,cudnn]==1.32.0'.
# ---------------------------------------------------------------------------------------------
FROM builder AS builder-gpu
ARG ONNXRUNTIME_GPU_SPEC="onnxruntime-gpu[cuda,cudnn]"
RUN ort_version="$(pip show onnxruntime | sed -n 's/^Version: //p')" \
    && pip uninstall -y onnxruntime \
    && pip install "${ONNXRUNTIME_GPU_SPEC}" \
    && python -c "import onnxruntime as ort; assert 'CUDAExecutionProvider' in ort.get_available_providers(), ort.get_available_providers()" \
    && echo "replaced onnxruntime ${ort_version} by $(pip show onnxruntime-gpu | sed -n 's/^Version: //p')" \
    && if pip show torch >/dev/null 2>&1; then echo 'torch must not be in the image' >&2; exit 1; fi
# The loader paths of the pip-installed CUDA/cuDNN libraries, for ldconfig in the gpu stage.
RUN python -c "import glob, os, sysconfig; d = os.path.join(sysconfig.get_paths()['purelib'], 'nvidia'); print('\n'.join(sorted({os.path.dirname(p) for p in glob.glob(d + '/**/lib*.so*', recursive=True)})))" \
       > /opt/venv/nvidia-libs.conf \
    && test -s /opt/venv/nvidia-libs.conf && cat /opt/venv/nvidia-libs.conf

# ---------------------------------------------------------------------------------------------
# runtime: slim Python, the venv, a non-root user. The default target.
# ---------------------------------------------------------------------------------------------
FROM python:${PYTHON_VERSION}-slim-${DEBIAN_RELEASE} AS runtime-base

# Set WITH_VIDEO=1 to install OSMesa for headless MuJoCo rendering (videos). Physics needs nothing.
ARG WITH_VIDEO=0
RUN if [ "$WITH_VIDEO" = "1" ]; then \
        apt-get update \
        && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends libosmesa6 \
        && rm -rf /var/lib/apt/lists/*; \
    fi

# The uid/gid the processes run as. Match the owner of the host's ./checkpoints directory
# (e.g. --build-arg APP_UID=$(id -u)) when checkpoints are uploaded through the control surface.
ARG APP_UID=10001
ARG APP_GID=10001
RUN groupadd --system --gid "${APP_GID}" diffuseloco \
    && useradd --system --uid "${APP_UID}" --gid diffuseloco --create-home \
       --home-dir /home/diffuseloco --shell /usr/sbin/nologin diffuseloco \
    && mkdir -p /checkpoints /data \
    && chown diffuseloco:diffuseloco /checkpoints /data

ENV PYTHONUNBUFFERED=1 \
    PYTHONDONTWRITEBYTECODE=1 \
    VIRTUAL_ENV=/opt/venv \
    PATH=/opt/venv/bin:$PATH \
    MUJOCO_GL=osmesa \
    DIFFUSELOCO_CHECKPOINT_DIR=/checkpoints

WORKDIR /home/diffuseloco
EXPOSE 8000
ENTRYPOINT ["diffuseloco"]
CMD ["--help"]

FROM runtime-base AS gpu
COPY --from=builder-gpu /opt/venv /opt/venv
RUN cp /opt/venv/nvidia-libs.conf /etc/ld.so.conf.d/zz-nvidia-pip.conf && ldconfig
# The NVIDIA Container Toolkit mounts the driver when these are set (compose: `gpus: all`).
ENV NVIDIA_VISIBLE_DEVICES=all \
    NVIDIA_DRIVER_CAPABILITIES=compute,utility
USER diffuseloco

# Last stage = what `docker build .` produces without --target.
FROM runtime-base AS runtime
COPY --from=builder /opt/venv /opt/venv
USER diffuseloco
