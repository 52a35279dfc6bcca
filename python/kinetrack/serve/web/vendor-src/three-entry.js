// The part of three.js the live view uses, bundled by esbuild into static/vendor/three/three.min.js
// (one IIFE exposing window.THREE). See static/vendor/README.md for the command.
export {
  Scene, PerspectiveCamera, WebGLRenderer, Color, Vector3, Quaternion, Group, Mesh, BoxGeometry,
  CylinderGeometry, ConeGeometry, MeshLambertMaterial, MeshBasicMaterial, AmbientLight, DirectionalLight,
  GridHelper, AxesHelper, ArrowHelper,
} from "three";
