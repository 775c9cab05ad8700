# The SAC learner: its checkpoints on a volume (it resumes from the newest after a
# restart) and served to the evaluator through the router. On the CPU by default; the
# gpu overlay requests a GPU and the CUDA image.
apiVersion: apps/v1
kind: StatefulSet
metadata:
  name: deadend-learner
spec:
  serviceName: deadend-learner
  replicas: 1
  selector:
    matchLabels: {app: deadend-learner}
  template:
    metadata:
      labels: {app: deadend-learner}
      annotations:
        prometheus.io/scrape: "true"
        prometheus.io/port: "9100"
    spec:
      # A pod whose process exits, crashed or killed, is started again (the role
      # resumes from its volume); the controller's own default, written out.
      restartPolicy: Always
      terminationGracePeriodSeconds: 60    # the final checkpoint on SIGTERM
      containers:
        - name: learner
          image: deadend-learner
          command: ["/usr/local/bin/deadend-learner"]
          args:
            - train
            - --config=/etc/deadend/learner.toml
            - --metrics-addr=$(POD_IP):9100
          env:
            - name: POD_IP
              valueFrom: {fieldRef: {fieldPath: status.podIP}}
          ports:
            - {name: metrics, containerPort: 9100}
          resources:
            requests: {cpu: "2", memory: 4Gi}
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
          requests: {storage: 10Gi}
