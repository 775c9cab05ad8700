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
      # A pod whose process exits, crashed or killed, is started again (the role
      # resumes from its volume); the controller's own default, written out.
      restartPolicy: Always
      terminationGracePeriodSeconds: 10    # every role stops within 2 s of SIGTERM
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
