# One image for every Tandem service; compose.yaml picks the command.
FROM python:3.11-slim
RUN apt-get update \
    && apt-get install -y --no-install-recommends libosmesa6 libegl1 \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /app
COPY pyproject.toml README.md ./
COPY shared shared
COPY services services
RUN pip install --no-cache-dir .
ENV MUJOCO_GL=osmesa PYTHONUNBUFFERED=1
ENTRYPOINT []
CMD ["tandem", "--help"]
