# AxisWatch app image: `docker compose up` from the repository root builds it.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 \
    AXISWATCH_FFTW_WISDOM=/app/fftw-wisdom.bin
WORKDIR /app
COPY pyproject.toml README.md ./
COPY backend ./backend
COPY sim_core ./sim_core
COPY frontend ./frontend
# Compile the jitted kernels and measure the FFT plans once into the image (a cold compile
# takes 6-25 s; the wisdom file is world-readable for the runtime user).
# The plant extra (PostgreSQL driver, Dramatiq) lets the same image run the plant profile.
RUN pip install ".[plant,fftw]" && python -c "import sim_core, sim_core.ae; sim_core.warm_up(); sim_core.ae.warm_up()" \
    && useradd --system --uid 10001 axiswatch && mkdir /data && chown axiswatch /data
USER axiswatch
VOLUME ["/data"]
EXPOSE 8000
CMD ["axiswatch", "serve", "--host", "0.0.0.0", "--port", "8000", "--data-dir", "/data"]
