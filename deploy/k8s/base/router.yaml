# The zenoh router every role connects to (tcp/deadend-router:7447).
apiVersion: apps/v1
kind: Deployment
metadata:
  name: deadend-router
spec:
  replicas: 1
  selector:
    matchLabels: {app: deadend-router}
  template:
    metadata:
      labels: {app: deadend-router}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9100"
    spec:
      # A pod whose process exits, crashed or killed, is started again (the role
      # resumes from its volume); the controller's own default, written out.
      restartPolicy: Always
      terminationGracePeriodSeconds: 10    # every role stops within 2 s of SIGTERM
      containers:
        - name: router
          image: deadend-roles
          command: ["/usr/local/bin/deadend-router"]
          args:
            - --config=/etc/deadend/router.toml
            - --listen=tcp/$(POD_IP):7447
            - --metrics-addr=$(POD_IP):9100
          env:
            - name: POD_IP
              valueFrom: {fieldRef: {fieldPath: status.podIP}}
          ports:
            - {name: zenoh, containerPort: 7447}
            - {name: metrics, containerPort: 9100}
          volumeMounts:
            - {name: roles, mountPath: /etc/deadend}
      volumes:
        - name: roles
          configMap: {name: deadend-roles}
---
apiVersion: v1
kind: Service
metadata:
  name: deadend-router
spec:
  selector: {app: deadend-router}
  ports:
    - {name: zenoh, port: 7447, targetPort: zenoh}
