apiVersion: 1
providers:
  - name: teleassist
    folder: teleassist
    type: file
    disableDeletion: true
    allowUiUpdates: false
    options:
      path: /var/lib/grafana/dashboards
