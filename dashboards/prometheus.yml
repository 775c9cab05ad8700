# Prometheus scrape config for a local deadend fleet. Every process binds /metrics on
# 127.0.0.1 at a free port; deadend-fleet writes their addresses (with role labels) to
# RUN_DIR/prometheus-targets.json and rewrites it when a restart moves one.
#   prometheus --config.file=dashboards/prometheus.yml --web.listen-address=127.0.0.1:9090
global:
  scrape_interval: 5s
scrape_configs:
  - job_name: deadend
    file_sd_configs:
      - files: ["../runs/local/prometheus-targets.json"]
        refresh_interval: 5s
