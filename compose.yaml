# gaitd on PostgreSQL: three replicas sharing one store and one job queue,
# behind one port (nginx spreads the requests over them).
#
#   GAITD_API_TOKEN=$(openssl rand -hex 32) docker compose up --build -d
#   curl -s localhost:8080/healthz
#
# Every replica serves every cached answer, and a job is computed once,
# by whichever replica is free (a replica that dies loses its jobs to the
# others after GAITD_LEASE_SECS). The database is on the `pgdata` volume.
services:
  postgres:
    image: postgres:16-bookworm
    environment:
      POSTGRES_USER: gaitd
      POSTGRES_PASSWORD: gaitd
      POSTGRES_DB: gaitd
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U gaitd -d gaitd"]
      interval: 2s
      timeout: 5s
      retries: 30

  gaitd:
    build: .
    image: gaitd
    environment:
      GAITD_DB: postgres://gaitd:gaitd@postgres:5432/gaitd
      GAITD_API_TOKEN: ${GAITD_API_TOKEN:?set GAITD_API_TOKEN, e.g. to $(openssl rand -hex 32)}
      GAITD_JOBS: "1"
      GAITD_LEASE_SECS: "30"
    depends_on:
      postgres:
        condition: service_healthy
    deploy:
      replicas: 3

  proxy:
    image: nginx:1.27-bookworm
    ports:
      - "8080:8080"
    configs:
      - source: nginx
        target: /etc/nginx/conf.d/default.conf
    depends_on:
      - gaitd

configs:
  nginx:
    content: |
      # The three replicas: Docker's DNS answers `gaitd` with every one.
      upstream gaitd {
          server gaitd:8080;
      }
      server {
          listen 8080;
          client_max_body_size 1m;
          location / {
              proxy_pass http://gaitd;
              proxy_http_version 1.1;
              proxy_set_header Host $host;
              proxy_set_header X-Forwarded-For $proxy_add_x_forwarded_for;
              proxy_read_timeout 60s;
          }
      }

volumes:
  pgdata:
