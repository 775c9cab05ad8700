# The evaluator: pulls each new learner checkpoint through the router and scores it on
# the validation slice.
apiVersion: apps/v1
kind: Deployment
metadata:
  name: deadend-evaluator
spec:
  replicas: 1
  selector:
    matchLabels: {app: deadend-evaluator}
  template:
    metadata:
      labels: {app: deadend-evaluator}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9100"
    spec:
      containers:
        - name: evaluator
          image: deadend-roles
          command: ["/usr/local/bin/deadend-eval"]
          args:
            - watch
            - --config=/etc/deadend/evaluator.toml
            - --metrics-addr=$(POD_IP):9100
          env:
            - name: POD_IP
              valueFrom: {fieldRef: {fieldPath: status.podIP}}
          ports:
            - {name: metrics, containerPort: 9100}
          volumeMounts:
            - {name: roles, mountPath: /etc/deadend}
            - {name: data, mountPath: /data}
      volumes:
        - name: roles
          configMap: {name: deadend-roles}
        - name: data
          emptyDir: {}
