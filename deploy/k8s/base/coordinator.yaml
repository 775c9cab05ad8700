# The curriculum coordinator: one tier for the whole fleet, announced to every actor.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: deadend-coordinator
spec:
  serviceName: deadend-coordinator
  replicas: 1
  selector:
    matchLabels: {app: deadend-coordinator}
  template:
    metadata:
      labels: {app: deadend-coordinator}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9100"
    spec:
      # A pod whose process exits, crashed or killed, is started again (the role
      # resumes from its volume); the controller's own default, written out.
      restartPolicy: Always
      terminationGracePeriodSeconds: 10    # every role stops within 2 s of SIGTERM
      containers:
        - name: coordinator
          image: deadend-roles
          command: ["/usr/local/bin/deadend-coordinator"]
          args:
            - --config=/etc/deadend/coordinator.toml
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
  volumeClaimTemplates:
    - metadata:
        name: data
      spec:
        accessModes: [ReadWriteOnce]
        resources:
          requests: {storage: 64Mi}
