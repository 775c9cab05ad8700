# The learner on one GPU: the image built with the CUDA libtorch
# (docker build --build-arg DEADEND_CUDA=1 --target learner ...), and a GPU request.
# The learner's device is `auto`: it says in its log whether it found CUDA.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
resources:
  - ../../base
images:
  - name: deadend-learner
    newName: deadend-learner
    newTag: cuda
patches:
  - target: {kind: StatefulSet, name: deadend-learner}
    patch: |-
      - op: add
        path: /spec/template/spec/containers/0/resources/limits
        value: {nvidia.com/gpu: 1}
