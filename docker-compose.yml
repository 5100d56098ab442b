# AxisWatch: the embedded default as one service on SQLite, data in a named volume.
#   docker compose up -d          -> http://127.0.0.1:8000/
# AXISWATCH_DEMO=true adds the GEISS demo machine with its (labelled) demo data.
# A whole plant (PostgreSQL, Redis, N workers, TLS reverse proxy): the `plant` profile below,
#   AXISWATCH_DB_PASSWORD=... docker compose --profile plant up -d proxy   (README "Plant deployment")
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


  # --- profile "plant": the same image on PostgreSQL, jobs on Redis, N workers, nginx (TLS) ---
  postgres:
    profiles: [plant]
    image: postgres:15
    environment:
      POSTGRES_DB: axiswatch
      POSTGRES_USER: axiswatch
      # No default: the postgres image refuses to initialise without a password.
      POSTGRES_PASSWORD: ${AXISWATCH_DB_PASSWORD:-}
    volumes:
      - axiswatch-pg:/var/lib/postgresql/data
    restart: unless-stopped
    stop_grace_period: 60s
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "axiswatch", "-d", "axiswatch"]
      interval: 10s
      timeout: 5s
      retries: 5
      start_period: 30s

  redis:
    profiles: [plant]
    image: redis:7
    # Append-only file: queued messages survive a Redis restart (the job rows are the truth
    # either way; the app re-sends what waited too long).
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - axiswatch-redis:/data
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 10s
      timeout: 5s
      retries: 5

  plant-app:
    profiles: [plant]
    image: axiswatch:latest
    build:
      context: .
      dockerfile: backend/Dockerfile
    environment: &plant-env
      AXISWATCH_ENVIRONMENT: production
      AXISWATCH_DATA_DIR: /data
      AXISWATCH_DATABASE_URL: postgresql+psycopg://axiswatch:${AXISWATCH_DB_PASSWORD:-}@postgres:5432/axiswatch
      AXISWATCH_QUEUE_URL: redis://redis:6379/0
      AXISWATCH_LOG_FORMAT: json
      AXISWATCH_METRICS_TOKEN: ${AXISWATCH_METRICS_TOKEN:-}
      AXISWATCH_DEMO: ${AXISWATCH_DEMO:-false}
      # X-Forwarded-Proto/-For are believed from the proxy alone (cookies get Secure behind
      # TLS; the login rate limit counts the real client): its fixed address on plant-edge.
      AXISWATCH_TRUSTED_PROXIES: ${AXISWATCH_PROXY_IP:-172.30.250.2}
      # The names users type for this server (nginx passes their Host on); others get 400,
      # which stops DNS-rebinding pages. Default: a plant-DNS short name, chosen as the
      # likeliest; set e.g. AXISWATCH_ALLOWED_HOSTS=axiswatch.plant.example,axiswatch
      AXISWATCH_ALLOWED_HOSTS: ${AXISWATCH_ALLOWED_HOSTS:-axiswatch}
    expose:
      - "8000"
    # Several app processes (each parses the uploads it receives, on one core) behind the
    # proxy, which resolves plant-app to every replica when it starts: restart the proxy
    # after changing the count (benchmarks/scale_out.py measures 1 -> 2).
    deploy:
      replicas: ${AXISWATCH_APP_REPLICAS:-1}
    networks: [default, plant-edge]
    volumes:
      - axiswatch-plant-data:/data
    depends_on:
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy
    restart: unless-stopped
    stop_grace_period: 30s
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/v1/health/ready', timeout=5).status != 200)"
      interval: 30s
      timeout: 10s
      retries: 3
      start_period: 60s

  worker:
    profiles: [plant]
    image: axiswatch:latest
    command: ["axiswatch", "worker", "--metrics-port", "9100"]
    environment: *plant-env
    deploy:
      # One worker per core of the host is the useful maximum (benchmarks/scale_out.py).
      replicas: ${AXISWATCH_WORKERS:-2}
    depends_on:
      plant-app:
        condition: service_healthy  # the app has migrated the schema
    restart: unless-stopped
    # A job in hand finishes, or is re-queued by the others when this one is gone.
    stop_grace_period: 60s
    healthcheck:
      test:
        - CMD
        - python
        - -c
        - "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:9100/metrics', timeout=5).status != 200)"
      interval: 30s
      timeout: 10s
      retries: 3
      start_period: 60s

  proxy:
    profiles: [plant]
    image: nginx:1.27-alpine
    ports:
      - "80:80"
      - "443:443"
    # Only on plant-edge, at the one address plant-app trusts for X-Forwarded-For.
    networks:
      plant-edge:
        ipv4_address: ${AXISWATCH_PROXY_IP:-172.30.250.2}
    volumes:
      - ./backend/deploy/nginx.conf:/etc/nginx/nginx.conf:ro
      # fullchain.pem + privkey.pem (README "Plant deployment")
      - axiswatch-tls:/etc/nginx/tls:ro
    depends_on:
      plant-app:
        condition: service_healthy
      worker:
        condition: service_started
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "wget", "-q", "-O", "/dev/null", "http://127.0.0.1/healthz"]
      interval: 30s
      timeout: 5s
      retries: 3

networks:
  # proxy <-> plant-app only, on a fixed subnet so the proxy's address is known in advance
  # (plant-app starts first, so it cannot look the proxy's name up; uvicorn takes addresses
  # only). Chosen: a /29 in 172.30/16, which Docker hands out by itself only after thirteen
  # other networks and plant LANs rarely use; AXISWATCH_EDGE_SUBNET with AXISWATCH_PROXY_IP
  # (an address inside it) move it.
  plant-edge:
    ipam:
      config:
        - subnet: ${AXISWATCH_EDGE_SUBNET:-172.30.250.0/29}

volumes:
  axiswatch-data:
  axiswatch-plant-data:
  axiswatch-pg:
  axiswatch-redis:
  axiswatch-tls:
