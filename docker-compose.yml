# Multi-machine deployment: PostgreSQL, two API replicas behind one port (nginx),
# and the retrain worker (the only process that runs the scheduler).
#   OZMIMIC_ADMIN_PASSWORD=... OZMIMIC_SECRET_KEY=... docker compose up --build
# then open http://localhost:8000 and log in as admin.
x-ozmimic-env: &ozmimic-env
  OZMIMIC_DATABASE_URL: postgresql+psycopg://ozmimic:ozmimic@db:5432/ozmimic
  OZMIMIC_ENV: production
  OZMIMIC_SECRET_KEY: ${OZMIMIC_SECRET_KEY:?set OZMIMIC_SECRET_KEY}
  OZMIMIC_ADMIN_PASSWORD: ${OZMIMIC_ADMIN_PASSWORD:?set OZMIMIC_ADMIN_PASSWORD}

services:
  db:
    image: postgres:15
    environment:
      POSTGRES_USER: ozmimic
      POSTGRES_PASSWORD: ozmimic
      POSTGRES_DB: ozmimic
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U ozmimic -d ozmimic"]
      interval: 2s
      timeout: 3s
      retries: 30

  api1: &api
    build: .
    image: ozmimic:latest
    command: ["ozmimic", "serve", "--host", "0.0.0.0", "--port", "8000", "--no-scheduler"]
    environment: *ozmimic-env
    depends_on:
      db:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/ready')"]
      interval: 5s
      timeout: 3s
      retries: 12

  api2: *api

  worker:
    image: ozmimic:latest
    command: ["ozmimic", "worker"]
    environment: *ozmimic-env
    depends_on:
      db:
        condition: service_healthy
      api1:
        condition: service_started

  proxy:
    image: nginx:1.27-alpine
    volumes:
      - ./deploy/nginx.conf:/etc/nginx/conf.d/default.conf:ro
    ports:
      - "8000:8000"
    depends_on:
      - api1
      - api2

volumes:
  pgdata:
