# tipforce on one host: PostgreSQL, the API server (HTTP 8000, OIP gRPC 8001) and two
# adaptation workers, all running the image the Dockerfile builds (no torch inside).
#
#   docker compose up -d --build            # build the image, start everything
#   docker compose exec server tipforce keys create --name ops --scope admin
#   docker compose logs -f worker-1 worker-2
#
# Start order, by health: postgres (pg_isready) → server (it migrates the registry
# database at start, then answers /v2/health/ready) → worker-1 (creates procrastinate's
# tables, healthy once they exist) → worker-2. The server and the workers share the
# `tipforce-data` volume: the workers read the model artifacts the server stored there.
# Set TIPFORCE_DB_PASSWORD in the environment or an .env file for anything but a trial.
# tests/robotio/test_compose.py checks this file against the code (no Docker engine there).

name: tipforce

x-tipforce: &tipforce
  build: .
  image: tipforce:latest
  restart: unless-stopped
  environment:
    TIPFORCE_DATABASE_URL: postgresql://tipforce:${TIPFORCE_DB_PASSWORD:-tipforce}@postgres:5432/tipforce
    TIPFORCE_JOBS: procrastinate
    TIPFORCE_DATA_DIR: /data
  volumes:
    - tipforce-data:/data

x-worker-health: &worker-health
  # The worker has no HTTP port (the image's HEALTHCHECK is the server's): healthy when
  # the database answers and procrastinate's job table exists.
  test: ["CMD", "python", "-c", "from sqlalchemy import create_engine, text; from app.settings import Settings; c = create_engine(Settings().database_url).connect(); c.execute(text('select count(*) from procrastinate_jobs')); c.close()"]
  interval: 15s
  timeout: 10s
  start_period: 30s
  retries: 3

services:
  postgres:
    image: postgres:16-bookworm
    restart: unless-stopped
    environment:
      POSTGRES_USER: tipforce
      POSTGRES_PASSWORD: ${TIPFORCE_DB_PASSWORD:-tipforce}
      POSTGRES_DB: tipforce
    volumes:
      - postgres-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U tipforce -d tipforce"]
      interval: 5s
      timeout: 5s
      start_period: 10s
      retries: 10

  server:
    <<: *tipforce
    command: ["tipforce", "serve", "--host", "0.0.0.0", "--port", "8000", "--grpc-port", "8001"]
    ports:
      - "8000:8000"
      - "8001:8001"
    depends_on:
      postgres:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import sys, urllib.request; r = urllib.request.urlopen('http://127.0.0.1:8000/v2/health/ready', timeout=4); sys.exit(0 if r.status == 200 else 1)"]
      interval: 10s
      timeout: 5s
      start_period: 60s
      retries: 3

  worker-1:
    <<: *tipforce
    command: ["tipforce", "worker"]
    depends_on:
      postgres:
        condition: service_healthy
      server:
        condition: service_healthy
    healthcheck: *worker-health

  worker-2:
    <<: *tipforce
    command: ["tipforce", "worker"]
    depends_on:
      postgres:
        condition: service_healthy
      server:
        condition: service_healthy
      worker-1:  # one worker creates procrastinate's tables; the second starts after
        condition: service_healthy
    healthcheck: *worker-health

volumes:
  postgres-data:
  tipforce-data:
