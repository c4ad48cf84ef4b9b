# Prometheus of deploy/docker-compose.yml: every teleassist service's /metrics (port 9464 inside
# its container, on the compose network only). A service of an inactive profile shows as down.
global:
  scrape_interval: 5s
  evaluation_interval: 5s

scrape_configs:
  - job_name: teleassist
    metrics_path: /metrics
    static_configs:
      - targets: ["logger:9464", "inference:9464", "policy:9464", "simulator:9464"]
        labels: { role: pipeline }
      - targets: ["adapter:9464", "adapter-sip-and-puff:9464", "adapter-joystick:9464", "adapter-head-array:9464"]
        labels: { role: input }
      - targets: ["study:9464"]
        labels: { role: study }
    relabel_configs:
      - source_labels: [__address__]   # instance = the compose service name, without the port
        regex: "([^:]+):\\d+"
        target_label: instance
        replacement: "$1"
