"""Terrain classifiers (Brooks-Iagnemma voting, TIC PNN, MCR features, SVM baseline), model files, evaluation."""
