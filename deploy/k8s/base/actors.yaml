# Actors: the replica count is the fleet's size, the pod index the actor id.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: deadend-actor
spec:
  serviceName: deadend-actor
  replicas: 4                   # = actors.count in fleet.toml
  podManagementPolicy: Parallel
  selector:
    matchLabels: {app: deadend-actor}
  template:
    metadata:
      labels: {app: deadend-actor}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9100"
    spec:
      # A pod whose process exits, crashed or killed, is started again (the role
      # resumes from its volume); the controller's own default, written out.
      restartPolicy: Always
      terminationGracePeriodSeconds: 10    # every role stops within 2 s of SIGTERM
      containers:
        - name: actor
          image: deadend-roles
          command: ["/usr/local/bin/deadend-actor"]
          args:
            - --config=/etc/deadend/actor.toml
            - --actor-id=$(POD_INDEX)
            - --metrics-addr=$(POD_IP):9100
          env:
            - name: POD_INDEX
              valueFrom: {fieldRef: {fieldPath: "metadata.labels['apps.kubernetes.io/pod-index']"}}
            - name: POD_IP
              valueFrom: {fieldRef: {fieldPath: status.podIP}}
          ports:
            - {name: metrics, containerPort: 9100}
          resources:
            requests: {cpu: "1", memory: 1Gi}
          volumeMounts:
            - {name: roles, mountPath: /etc/deadend}
            - {name: episodes, mountPath: /data}
      volumes:
        - name: roles
          configMap: {name: deadend-roles}
        - name: episodes
          emptyDir: {}
