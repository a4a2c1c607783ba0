# One image for every process of the swarm (router, world, monitor, robots, and the
# `swarm node` of a host, which starts that host's processes inside its own container);
# the compose file from `swarm compose` picks the command per service (docs/compose.md).
FROM python:3.11-slim
WORKDIR /app
ENV PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
COPY pyproject.toml README.md ./
COPY swarm_bus ./swarm_bus
COPY robot_agent ./robot_agent
COPY world_service ./world_service
COPY monitor ./monitor
# deploy/credentials/ (from `swarm compose -o deploy/...`) is not copied: .dockerignore leaves it out
COPY deploy ./deploy
RUN pip install .
# robots listen for their peers inside the compose network only; the router is published
EXPOSE 7447
CMD ["python", "-m", "deploy.cli", "--help"]
