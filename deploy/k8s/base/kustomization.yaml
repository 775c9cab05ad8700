# A deadend training fleet on Kubernetes (docs/kubernetes.md):
#   kubectl apply -k deploy/k8s/base                  # CPU learner
#   kubectl apply -k deploy/k8s/overlays/gpu          # the learner on a GPU
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: deadend
labels:
  - pairs:
      app.kubernetes.io/part-of: deadend
resources:
  - namespace.yaml
  - router.yaml
  - replay.yaml
  - learner.yaml
  - coordinator.yaml
  - actors.yaml
  - evaluator.yaml
configMapGenerator:
  # The role files deadend-fleet renders from fleet.toml (the local fleet's code).
  - name: deadend-roles
    files:
      - config/router.toml
      - config/shard.toml
      - config/learner.toml
      - config/coordinator.toml
      - config/actor.toml
      - config/evaluator.toml
images:
  - name: deadend-roles
    newName: deadend-roles
    newTag: latest
  - name: deadend-learner
    newName: deadend-learner
    newTag: latest
