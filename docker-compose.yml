# AxisWatch: the embedded default as one service on SQLite, data in a named volume.
#   docker compose up -d          -> http://127.0.0.1:8000/
# AXISWATCH_DEMO=true adds the GEISS demo machine with its (labelled) demo data.
name: axiswatch

services:
  app:
    build:
      context: .
      dockerfile: backend/Dockerfile
    image: axiswatch:latest
    environment:
      AXISWATCH_ENVIRONMENT: production
      AXISWATCH_DATA_DIR: /data
      AXISWATCH_DEMO: ${AXISWATCH_DEMO:-false}
    ports:
      # Loopback only: put a TLS reverse proxy in front to serve a plant network.
      - "127.0.0.1:8000:8000"
    volumes:
      - axiswatch-data:/data
    restart: unless-stopped
    # One process (SQLite single writer); stop gracefully so the last commit lands.
    stop_grace_period: 30s
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health', timeout=5).status != 200)"
      interval: 30s
      timeout: 10s
      retries: 3
      start_period: 60s

volumes:
  axiswatch-data:
