# Replay shards: one pod and one volume each; the pod index is the shard id, and a
# restarted pod restores its shard's checkpoint from its volume.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: deadend-replay
spec:
  serviceName: deadend-replay
  replicas: 2                   # = shards.count in fleet.toml
  selector:
    matchLabels: {app: deadend-replay}
  template:
    metadata:
      labels: {app: deadend-replay}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9100"
    spec:
      # A pod whose process exits, crashed or killed, is started again (the role
      # resumes from its volume); the controller's own default, written out.
      restartPolicy: Always
      terminationGracePeriodSeconds: 120   # the shard checkpoints on SIGTERM
      containers:
        - name: replay
          image: deadend-roles
          command: ["/usr/local/bin/deadend-replay"]
          args:
            - --config=/etc/deadend/shard.toml
            - --shard=$(POD_INDEX)
            - --metrics-addr=$(POD_IP):9100
          env:
            - name: POD_INDEX
              valueFrom: {fieldRef: {fieldPath: "metadata.labels['apps.kubernetes.io/pod-index']"}}
            - name: POD_IP
              valueFrom: {fieldRef: {fieldPath: status.podIP}}
          ports:
            - {name: metrics, containerPort: 9100}
          resources:
            requests: {cpu: "1", memory: 2Gi}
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
          requests: {storage: 4Gi}
---
apiVersion: v1
kind: Service
metadata:
  name: deadend-replay
spec:
  clusterIP: None
  selector: {app: deadend-replay}
  ports:
    - {name: metrics, port: 9100, targetPort: metrics}
